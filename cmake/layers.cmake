# The layers: every library folder, lowest first, and what each may include besides
# itself. A folder may include the folders it names and, through them, what they may
# include; never a later folder, and never a folder outside that closure (drivers/ and
# the pipeline's stages do not see each other). tests/ and fuzz/ stand above them all.
set(OMNILUX_LAYERS
  core                   # Result and Error, checks of numbers, JSON fields, logging, helpers
  schema                 # keys bound to struct fields: TOML read, printed back, documented
  drivers                # the Camera interface and its backends, recordings
  pipeline/calibration   # the board, Tsai's camera and its calibration
  pipeline/hdr           # brackets, the response curve, the merge
  pipeline/map           # the fisheye model, features, stereo, mesh, radiance map
  render                 # Embree scenes, irradiance, shading, shadows, layers, compositor
  config                 # the rig config
  sim                    # the simulated rig, its scene files, synthetic inputs
  app                    # the method as the rig runs it
  runtime                # the daemon's threads, state, outputs, HTTP, systemd
  bench                  # speed against error of every stage
  cli)                   # the omnilux binary and its subcommands

set(OMNILUX_USES_core "")
set(OMNILUX_USES_schema core)
set(OMNILUX_USES_drivers core)
set(OMNILUX_USES_pipeline/calibration core)
set(OMNILUX_USES_pipeline/hdr core)
set(OMNILUX_USES_pipeline/map pipeline/hdr)
set(OMNILUX_USES_render pipeline/calibration pipeline/map)
set(OMNILUX_USES_config schema drivers render)
set(OMNILUX_USES_sim config)
set(OMNILUX_USES_app config)
set(OMNILUX_USES_runtime app)
set(OMNILUX_USES_bench runtime sim)
set(OMNILUX_USES_cli bench)

# The libraries' folders in link order (pipeline/ is one library of three stages).
set(OMNILUX_LIBRARY_FOLDERS core schema drivers pipeline render config sim app runtime bench cli)
