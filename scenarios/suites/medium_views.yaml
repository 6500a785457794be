# Medium range on views nobody tuned for: other mockups, approach axes, Sun elevations and phases.
# Run and summarised by `python benchmarks/medium_views.py` (render 1024x768 at 8 spp, 80 frames each).
name: medium_views
entries:
  comms_rbar_highsun: {scenario: mv_comms_rbar_highsun, variant: default, overrides: &o {frames: 80, render: {spp: 8}}}
  comms_vbar_backlit: {scenario: mv_comms_vbar_backlit, variant: default, overrides: *o}
  comms_interface_lowsun: {scenario: mv_comms_interface_lowsun, variant: default, overrides: *o}
  radarsat_rbar_sun70: {scenario: mv_radarsat_rbar_sun70, variant: default, overrides: *o}
  radarsat_vbar_backlit: {scenario: mv_radarsat_vbar_backlit, variant: default, overrides: *o}
  radarsat_interface_highsun: {scenario: mv_radarsat_interface_highsun, variant: default, overrides: *o}
  cubesat_vbar: {scenario: mv_cubesat_vbar, variant: default, overrides: *o}
  cubesat_rbar_backlit: {scenario: mv_cubesat_rbar_backlit, variant: default, overrides: *o}
