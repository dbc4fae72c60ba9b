# Parameters of the validator node (/locoman/validate_plan).
/**/validator:
  ros__parameters:
    # Scene the plans are checked in (absolute, or relative to the project root).
    scene_file: config/scenes/mosar_demonstrator.yaml
    # Forward-dynamics integration rate in Hz (the robots' joint control runs at 1 kHz).
    simulation_rate: 1000.0
    # Largest allowed difference between the simulated and the planned joint positions, rad.
    tracking_tolerance: 0.02
