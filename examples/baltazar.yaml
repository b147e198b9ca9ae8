# The affordance stages on real robot data: the Baltazar trials (Salvi et al. 2012, the same
# robot, primitives and variables as the paper; GPL, so never copied into this repository)
# instead of the simulator. Name any discrete trial table in the Baltazar form:
#
#   pipeline run -f examples/baltazar.yaml --set params.trials_file=/path/to/affdata.tsv
#   pipeline run -f examples/baltazar.yaml      # reads data/baltazar/affdata.tsv (git-ignored)
#
# The file is bayesian_net/config/affdata.txt of github.com/giampierosalvi/AffordancesAndSpeech
# (docs/modelling.md). The default path is relative to this file's directory (examples/): the
# git-ignored data/ folder of the repository, where you may put your copy. The imported table
# is not published to results/ (licence); the network, its drawings, the Fig. 2 table and the
# recognition results are.
version: 1
seed: 2007
# Inputs outside this file's directory are read only from the places listed here (data
# elsewhere, as with --set params.trials_file=/path/affdata.tsv, needs --allow-outside).
allow_paths: [../data/baltazar]
params:
  trials_file: ../data/baltazar/affdata.tsv
stages:
  trials:
    uses: import_trials
    inputs:
      trials: ${params.trials_file}
    params:
      skip_columns: [Exp]
  affordances:
    uses: learn_affordances
    inputs:
      trials: trials.trials
    params:
      structure: mcmc
  s1:
    uses: learn_affordances
    inputs:
      trials: trials.trials
    params:
      structure: S1
  s2:
    uses: learn_affordances
    inputs:
      trials: trials.trials
    params:
      structure: S2
  # Real trials have no continuous effects, so only the own view (leave-one-out) is
  # evaluated here; the external view needs the simulator (examples/affordances.yaml).
  recognition:
    uses: recognition
    inputs:
      network: affordances.network
      trials: trials.trials
  recognition_s1:
    uses: recognition
    inputs:
      network: s1.network
      trials: trials.trials
