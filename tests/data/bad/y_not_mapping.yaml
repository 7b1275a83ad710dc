# expect: 2:1 invalid spec: a YAML spec must be a mapping
- just
- a list
