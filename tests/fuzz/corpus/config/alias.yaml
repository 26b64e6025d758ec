lasercal_config: 1
cell: &c {camera: {fu: 1}}
plan: *c
