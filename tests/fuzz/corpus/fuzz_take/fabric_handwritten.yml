square_mm: 20
name: "sleeve"
