%YAML:1.0
square_mm: -3
