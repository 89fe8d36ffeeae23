# The Johnnie HIL bench in a container: vcan interfaces in the container's network namespace, logs in /logs.
# Build from the repository root:  docker build -f docker/Dockerfile -t johnnie-bench .
FROM python:3.11-slim-bookworm

# iproute2: `ip link add ... type vcan`; can-utils: candump/canbusload next to the bench; libegl1 + Mesa for
# offscreen rendering (MUJOCO_GL=egl); setpriv (util-linux) drops to the runtime user after creating vcan.
RUN apt-get update \
    && apt-get install -y --no-install-recommends iproute2=6.1.* can-utils=2023.* libegl1=1.6.* libgl1-mesa-dri=22.3.* \
    && rm -rf /var/lib/apt/lists/*

RUN useradd --create-home --uid 1000 bench && mkdir /logs && chown bench:bench /logs

WORKDIR /opt/johnnie-bench
COPY pyproject.toml README.md ./
COPY bench ./bench
COPY canbus ./canbus
COPY dbc ./dbc
COPY firmware_emulator ./firmware_emulator
COPY host_controller ./host_controller
COPY budgets.toml ./
RUN pip install --no-cache-dir .

COPY docker/entrypoint.sh /usr/local/bin/johnnie-entrypoint
ENV MUJOCO_GL=egl PYTHONUNBUFFERED=1
VOLUME ["/logs"]
WORKDIR /logs
# root only until the entrypoint has created the vcan interfaces; it then runs johnnie-bench as "bench"
ENTRYPOINT ["johnnie-entrypoint"]
CMD ["run", "walk", "--transport", "socketcan:vcan*", "--out", "/logs/walk.mcap"]
