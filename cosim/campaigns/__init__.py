"""Many runs: campaigns over a scenario's seeds and parameters, and the robustness study."""
