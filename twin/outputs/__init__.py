"""What a run leaves: the summary's report and JUnit (`report`), figures (`figures`), the
comparison with a baseline (`compare`), the MCAP archive (`recording`), the Rerun replay
(`rerun_view`, `screenshot`), output directories (`outdir`) and progress (`progress`)."""
