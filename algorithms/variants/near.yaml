description: the default with the tracker's near phases (tracking.near_m 5) - below 5 m of median depth the grid phase stops at 1 mm / 0.1 deg and up to 30 exact passes follow; measured in the notes of issue 9, not the default
base: default
# close in the grid's closest samples (cells of 4.75 cm on comms) pull ICP along a weakly held direction: from the
# truth on a mv_comms_interface_lowsun cloud at 3.9 m the grid phase ends 0.5 deg / 1 cm off, exact passes from the
# truth stay at 0.01 deg / 0.3 mm; on the 8 mv_* views 5-2 m requirement fraction: comms_rbar_highsun 0.10 -> 0.55,
# comms_interface_lowsun 0.74 -> 0.97, radarsat_interface_highsun 0.71 -> 0.77, comms_vbar_backlit 0.48 -> 0.55, but
# availability comms_vbar_backlit 0.96 -> 0.88 (one half turn taken at 3.1 m), radarsat_rbar_sun70 0.83 -> 0.79, and
# make demo's ICP about 1.4x the time for the same bands (issue 9's note)
tracking: {config: {near_m: 5.0}}
