%YAML:1.0
---
# skincap take (docs/take-format.md)
skincap_take_version: 1
image_format: pgm
