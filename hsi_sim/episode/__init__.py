"""The episode record: what a rollout produced, saved as episode.npz + episode.json."""
