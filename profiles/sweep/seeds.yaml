# Five seeds of the bundled agent's training profile: the spread an RL result needs.
# On one 2-core machine two trials run at once (1 CPU, 1 torch thread each), about half an hour each.
name: seeds
base: ../train/tornado.yaml
seeds: [1, 2, 3, 4, 5]
search:
  method: grid
resources:
  cpus: 1
  torch_threads: 1
