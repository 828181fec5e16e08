# The three seeds behind the bundled agent: tornado.yaml, seeds 1-3, two at a time on one
# 2-core machine (1 CPU, 1 torch thread each). The bundled actor is the one of these chosen
# on a separate selection seed (docs/agent.md).
name: agent
base: ../train/tornado.yaml
seeds: [1, 2, 3]
search:
  method: grid
resources:
  cpus: 1
  torch_threads: 1
  max_concurrent: 2
