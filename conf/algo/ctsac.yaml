# CT-SAC: SAC whose exploration takes the tutor's action (clipped to the action space) with
# probability omega (top-level key), eq. (5.10); otherwise SAC's own sampling. As algo=sac else.
defaults:
  - sac
  - _self_
name: ctsac
