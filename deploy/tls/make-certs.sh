#!/usr/bin/env bash
# Make a private CA, a workstation certificate and one certificate per robot, plus the
# fleet's tokens file (the workstation's) and one token file per robot (that robot's own),
# for the compose "tls" profile (docker-compose.yml) or a real network.
#   deploy/tls/make-certs.sh [OUT_DIR] [WORKSTATION_NAME] [ROBOT...]
# Defaults: deploy/tls/out, the compose service name "workstation-tls", robot1.
# A robot's certificate names that robot only (CN and DNS subjectAltName = the robot id;
# IP 127.0.0.1 too, for its own --listen port on loopback): the workstation admits a
# robot only with a certificate naming it. Give each robot ROBOT.pem, ROBOT.key and
# ROBOT.token, never the fleet's tokens file.
# Nothing this writes is committed (deploy/tls/out is git-ignored): keep the keys private.
set -euo pipefail
out="${1:-$(dirname "$0")/out}"
name="${2:-workstation-tls}"
shift $(( $# > 2 ? 2 : $# ))
robots=("${@:-robot1}")
for robot in "${robots[@]}"; do  # each becomes a file name and a certificate's name: plain ids only
    case "$robot" in
        workstation|ca|tokens|*[!A-Za-z0-9_-]*|'')
            echo "make-certs.sh: expected a robot id such as robot1, found '$robot'" >&2; exit 2 ;;
    esac
done
mkdir -p "$out"
umask 077
key=(-newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes)

openssl req -x509 "${key[@]}" -keyout "$out/ca.key" -out "$out/ca.pem" -days 365 -subj "/CN=khepera-shop CA" \
    -addext "basicConstraints=critical,CA:TRUE" -addext "keyUsage=critical,keyCertSign,cRLSign" 2>/dev/null

leaf() {  # leaf NAME USAGE SAN
    printf 'basicConstraints=critical,CA:FALSE\nkeyUsage=critical,digitalSignature\nextendedKeyUsage=%s\nsubjectAltName=%s\nsubjectKeyIdentifier=hash\nauthorityKeyIdentifier=keyid\n' \
        "$2" "$3" > "$out/$1.ext"
    openssl req "${key[@]}" -keyout "$out/$1.key" -out "$out/$1.csr" -subj "/CN=$1" 2>/dev/null
    openssl x509 -req -in "$out/$1.csr" -CA "$out/ca.pem" -CAkey "$out/ca.key" -CAcreateserial \
        -out "$out/$1.pem" -days 365 -extfile "$out/$1.ext" 2>/dev/null
    rm -f "$out/$1.csr" "$out/$1.ext"
}

leaf workstation serverAuth "DNS:$name,DNS:localhost,IP:127.0.0.1"
: > "$out/tokens"
for robot in "${robots[@]}"; do
    leaf "$robot" "serverAuth,clientAuth" "DNS:$robot,IP:127.0.0.1"
    token="$(openssl rand -hex 16)"
    printf '%s %s\n' "$robot" "$token" >> "$out/tokens"      # the fleet's: the workstation's --tokens
    printf '%s %s\n' "$robot" "$token" > "$out/$robot.token" # the robot's own: its --token-file
done
chmod 600 "$out"/*.key "$out/tokens" "$out"/*.token
# The containers run as an unprivileged user: let it read the certificates (not the CA key).
chmod 644 "$out"/*.pem
echo "made $out: ca.pem, workstation.pem/.key, ${robots[*]/%/.pem/.key/.token}, tokens"
