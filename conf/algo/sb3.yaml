# Any off-policy class of stable-baselines3, sb3-contrib or your own module, tutored through
# ctrl-bench's exploration hook: algo.class=MODULE:CLASS (e.g. sb3_contrib:TQC), its constructor
# arguments as algo.kwargs.NAME (+algo.kwargs.NAME=VALUE on the command line); stable-baselines3's
# own defaults for every argument not given. Tutored with probability omega (top-level key) when
# omega > 0, with tutor=NAME; omega=0: the class as it is.
_target_: ctrl_bench.agents.catalog.SB3  # the algorithm's declaration (ctrl_bench/agents/catalog.py)
name: sb3
class: ???             # required: MODULE:CLASS of an OffPolicyAlgorithm subclass
engine: gym            # stable-baselines3 trains it
policy: MlpPolicy      # MlpPolicy, CnnPolicy or MultiInputPolicy
snapshot_episode: ${episodes}  # greedy control metrics after this episode (the final policy)
kwargs: {}             # the class's constructor arguments (learning_rate, buffer_size, ...)
