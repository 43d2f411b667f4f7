"""Tests of nipstwin."""
