# The Johnnie HIL bench in a container: vcan interfaces (or, without the vcan module, the host-local UDP
# fallback on lo) in the container's own network namespace, logs in /logs.
# Build from the repository root:  docker build -f docker/Dockerfile -t johnnie-bench .
# BASE: any Debian bookworm image with python3 (3.11) and its venv module. The default is the official one; CI,
# which reaches no container registry, builds the same steps on a base made from Debian's packages (mmdebstrap).
ARG BASE=python:3.11-slim-bookworm

# The dependency list (and the build backend) alone, read from pyproject.toml: the install below is redone only
# when the list changes, not when the code or the rest of pyproject.toml does.
FROM ${BASE} AS requirements
COPY pyproject.toml /tmp/
RUN python3 -c 'import tomllib; p = tomllib.load(open("/tmp/pyproject.toml", "rb")); \
print("\n".join(p["build-system"]["requires"] + p["project"]["dependencies"]))' > /tmp/requirements.txt

FROM ${BASE}

# iproute2: `ip link add ... type vcan` and lo's multicast route; can-utils: candump/canbusload next to the bench;
# libegl1 + Mesa for offscreen rendering (MUJOCO_GL=egl); setpriv (util-linux, essential) drops to "bench".
RUN apt-get update \
    && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends \
        iproute2=6.1.* can-utils=2020.11.* libegl1=1.6.* libgl1-mesa-dri=22.3.* \
    && rm -rf /var/lib/apt/lists/*

RUN useradd --create-home --uid 1000 bench && mkdir /logs && chown bench:bench /logs

# A venv, not the system pip: Debian's own Python is externally managed (PEP 668).
ENV VIRTUAL_ENV=/opt/venv PATH=/opt/venv/bin:$PATH PIP_NO_CACHE_DIR=1 PIP_DISABLE_PIP_VERSION_CHECK=1
RUN python3 -m venv /opt/venv

# The dependencies before the code. A CA bundle for pip can be handed in as the build secret "pip_cert" (behind a
# TLS-inspecting proxy); it is mounted for this step only and never stored in the image.
COPY --from=requirements /tmp/requirements.txt /tmp/requirements.txt
RUN --mount=type=secret,id=pip_cert \
    if [ -s /run/secrets/pip_cert ]; then export PIP_CERT=/run/secrets/pip_cert; fi \
    && pip install -r /tmp/requirements.txt

WORKDIR /opt/johnnie-bench

# The project itself, installed non-editably like a user's wheel (no network: everything is there).
COPY pyproject.toml README.md LICENSE budgets.toml ./
COPY dbc ./dbc
COPY canbus ./canbus
COPY firmware_emulator ./firmware_emulator
COPY host_controller ./host_controller
COPY bench ./bench
RUN pip install --no-deps --no-build-isolation --no-index . && rm -rf build ./*.egg-info

COPY docker/entrypoint.sh /usr/local/bin/johnnie-entrypoint
ENV MUJOCO_GL=egl PYTHONUNBUFFERED=1
VOLUME ["/logs"]
WORKDIR /logs
# root only until the entrypoint has set up the buses (NET_ADMIN); it then runs johnnie-bench as "bench" with no
# capability (SETUID/SETGID let it switch). The transport is the bench's default: socketcan:vcan* where vcan
# exists, else the host-local UDP fallback.
ENTRYPOINT ["johnnie-entrypoint"]
CMD ["run", "walk", "--out", "/logs/walk.mcap"]
