# Your own tabular agent, no edit to ctrl-bench (docs/extending.md, "Your own tabular agent"):
#   ctrl-bench run env=gym env.id=CliffWalking-v1 algo=agent algo._target_=mymodule.make_agent
#       algo.name=sarsa +algo.kwargs.alpha=0.5
# The factory is called as make_agent(n_states, n_actions, rng, **algo.kwargs) in each session.
_target_: ???          # required: the factory, module.name (module on PYTHONPATH)
name: ???              # required: the agent's name, its rows' label in tables
engine: gym            # a Python loop over the gymnasium env
kwargs: {}             # the factory's keyword arguments
