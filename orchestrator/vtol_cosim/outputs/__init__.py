"""What a run writes: the recorders, the streamed CSV and .mat files, safe output files."""
