"""hic: Hierarchical Impedance Control."""
