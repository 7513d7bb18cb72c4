"""Many runs: batches, sweeps into resumable stores, sensitivity."""
