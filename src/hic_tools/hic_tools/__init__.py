"""hic_tools: recorder, bags, check, replay, plot, demo, the run supervisor and the hic CLI."""
