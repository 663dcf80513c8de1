#!/usr/bin/env bash
# Makes a team's TLS material with openssl: a certificate authority, and a
# key and certificate for the router, the server and each robot. The common
# names are what the router's access control knows each one by, and the
# files are named after them: <team>.router, <team>.server, <team>.<robot>
# (.pem and .key), beside ca.pem.
#
#   deploy/zenoh/make-certs.sh OUT_DIR TEAM ROUTER_HOST ROBOT...
#   deploy/zenoh/make-certs.sh /etc/datcos/tls datcos 192.168.1.10 r1 r2 r3 r4 r5
#
# ROUTER_HOST (an IP address or a DNS name) goes into the router's
# certificate: the robots check it when they connect. Existing files are
# kept, so adding a robot later reuses the same authority, and a venue's
# organisers can issue every team's files from one authority (see
# deploy/zenoh/README.md). The keys are written 0600: copy each robot only
# its own key and certificate, and ca.pem.
set -euo pipefail
[ $# -ge 3 ] || { sed -n 2,13p "$0" >&2; exit 2; }
out=$1 team=$2 host=$3
shift 3
mkdir -p "$out"
umask 077
days=${DATCOS_CERT_DAYS:-400}

if [ ! -f "$out/ca.pem" ]; then
  openssl req -x509 -newkey ec -pkeyopt ec_paramgen_curve:P-256 -nodes \
    -keyout "$out/ca.key" -out "$out/ca.pem" -days "$days" \
    -subj "/CN=datcos CA ($team)" 2>/dev/null
fi

# issue CN [SAN]: CN.key and CN.pem
issue() {
  local cn=$1 san=${2:-} name=$1
  [ -f "$out/$name.pem" ] && return
  openssl req -newkey ec -pkeyopt ec_paramgen_curve:P-256 -nodes \
    -keyout "$out/$name.key" -out "$out/$name.csr" -subj "/CN=$cn" 2>/dev/null
  local ext="$out/$name.ext"
  {
    echo "basicConstraints=CA:FALSE"
    echo "keyUsage=digitalSignature,keyEncipherment"
    echo "extendedKeyUsage=serverAuth,clientAuth"
    # A certificate without a DNS or IP name is refused by rustls, so every
    # one names at least its common name.
    echo "subjectAltName=${san:-DNS:$cn}"
  } >"$ext"
  openssl x509 -req -in "$out/$name.csr" -CA "$out/ca.pem" -CAkey "$out/ca.key" \
    -CAcreateserial -out "$out/$name.pem" -days "$days" -extfile "$ext" 2>/dev/null
  rm -f "$out/$name.csr" "$ext"
}

# The server on the coach laptop reaches the router on localhost.
if [[ $host =~ ^[0-9.]+$ || $host == *:* ]]; then san="IP:$host"; else san="DNS:$host"; fi
san="$san,DNS:$team.router,DNS:localhost,IP:127.0.0.1"
issue "$team.router" "$san"
issue "$team.server"
for robot in "$@"; do issue "$team.$robot"; done
chmod 0644 "$out"/*.pem
echo "TLS material for team $team in $out: ca.pem and $team.{router,server$(printf ',%s' "$@")}.{pem,key}"
