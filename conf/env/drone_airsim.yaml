# The drone suite against a running AirSim server (pip install -e ".[airsim]").
name: drone_airsim
max_episode_steps: ${oc.select:scale.max_episode_steps,200}
reward_transform: raw
benchmark_seed: 0
