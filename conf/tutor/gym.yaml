# env=gym has no tutor of its own: name one with tutor=NAME or tutor._target_=package.module.factory
# (its arguments: +tutor.KEY=VALUE). ql, dqn and random run without; ctql, pctql, ctdqn, tutor need one.
_target_: null
