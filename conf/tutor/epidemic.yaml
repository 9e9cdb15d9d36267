# env=epidemic's default control: the regional feedback (6.11); see epidemic_*.yaml for the others.
defaults:
  - epidemic_regional
