# docker compose -f docker/compose.yaml run --rm bench                      # a walk, log in ./logs/walk.mcap
# docker compose -f docker/compose.yaml run --rm bench timing /logs/walk.mcap --budget /opt/johnnie-bench/budgets.toml
# docker compose -f docker/compose.yaml run --rm bench replay /logs/walk.mcap --into host
# The host needs the vcan module: sudo modprobe vcan
services:
  bench:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: johnnie-bench
    cap_add:
      - NET_ADMIN  # to create vcan0..4 inside the container's own network namespace; nothing else
    network_mode: none  # no network at all: the bench talks over vcan, which is per namespace
    volumes:
      - ./logs:/logs
