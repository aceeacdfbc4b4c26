"""The viewer harness: Foxglove Studio's open-source app in headless Chromium, for tests/test_viewer.py
(README.md in this folder says how it works)."""
