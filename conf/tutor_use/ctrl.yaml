# The thesis's way (eq. 5.10): at each training step the tutor acts with probability omega.
name: ctrl
