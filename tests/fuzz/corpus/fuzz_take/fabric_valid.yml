%YAML:1.0
---
# skincap fabric (docs/take-format.md): checker square at rest [mm]
square_mm: 20.
