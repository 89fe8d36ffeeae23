#!/bin/sh
# Container entrypoint: create the bench's vcan interfaces in the container's own network namespace (needs
# cap_add NET_ADMIN, nothing more), then run johnnie-bench as the unprivileged user "bench".
# vcan is a kernel module: the HOST must have it loaded (`sudo modprobe vcan`); a container cannot load it.
set -eu

BUSES="${JOHNNIE_BUSES:-5}"
RUN_AS="${JOHNNIE_USER:-bench}"

create_vcan() {
    i=0
    while [ "$i" -lt "$BUSES" ]; do
        dev="vcan$i"
        if ! ip link show "$dev" >/dev/null 2>&1; then
            if ! err=$(ip link add dev "$dev" type vcan 2>&1); then
                case "$err" in
                    *"Unknown device type"* | *"not supported"* | *"Not supported"*)
                        echo "johnnie-bench: the host kernel has no vcan module loaded." >&2
                        echo "  run on the HOST: sudo modprobe vcan   (Debian/Ubuntu: it is in linux-modules-extra-\$(uname -r))" >&2
                        echo "  or use the host-local fallback: docker compose run bench run walk --transport udp" >&2
                        exit 3 ;;
                    *"Operation not permitted"*)
                        echo "johnnie-bench: no permission to create $dev: start the container with cap_add NET_ADMIN" >&2
                        exit 4 ;;
                    *)
                        echo "johnnie-bench: cannot create $dev: $err" >&2
                        exit 5 ;;
                esac
            fi
        fi
        ip link set up "$dev"
        i=$((i + 1))
    done
}

if [ "${JOHNNIE_SKIP_VCAN:-0}" != "1" ]; then
    create_vcan
fi
if [ "$(id -u)" = "0" ]; then
    exec setpriv --reuid="$RUN_AS" --regid="$RUN_AS" --init-groups johnnie-bench "$@"
fi
exec johnnie-bench "$@"
