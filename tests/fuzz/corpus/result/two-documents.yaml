lasercal_result: 1
...
---
lasercal_result: 1
