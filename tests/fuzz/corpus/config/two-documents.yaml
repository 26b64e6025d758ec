lasercal_config: 1
---
lasercal_config: 1
