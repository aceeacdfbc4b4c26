"""The paper's closed loop: scenarios, the controller blocks and how they connect to the plant,
the Foxglove scene, and one run of a scenario."""
