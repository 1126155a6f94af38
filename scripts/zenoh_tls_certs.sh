#!/usr/bin/env bash
# Certificates for Zenoh over TLS (docs/wire.md, "Zenoh over TLS"), made with openssl:
#   bash scripts/zenoh_tls_certs.sh DIR [NAME ...]
# writes into DIR (created, files owner-only):
#   ca.pem, ca.key          a private certificate authority (10 years)
#   router.pem, router.key  the router's certificate, signed by the CA, valid for every NAME
#                           (default: localhost 127.0.0.1; in docker-compose.yml: zenoh)
#   client.pem, client.key  a client certificate signed by the CA, for mutual TLS
# Keys are ECDSA P-256. Keep ca.key offline: whoever holds it can mint certificates.
set -euo pipefail

if [[ $# -lt 1 ]]; then
  echo "usage: $0 DIR [NAME ...]   (NAME: a DNS name or an IP address of the router)" >&2
  exit 2
fi
dir=$1
shift
names=("$@")
[[ ${#names[@]} -gt 0 ]] || names=(localhost 127.0.0.1)

san=""
for name in "${names[@]}"; do
  if [[ $name =~ ^[0-9.]+$ || $name == *:* ]]; then kind=IP; else kind=DNS; fi
  san+="${san:+,}$kind:$name"
done

umask 077
mkdir -p "$dir"
cd "$dir"

key() { openssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -out "$1" 2>/dev/null; }

key ca.key
openssl req -x509 -new -key ca.key -days 3650 -subj "/CN=uav-oran Zenoh CA" \
  -addext "basicConstraints=critical,CA:TRUE" -addext "keyUsage=critical,keyCertSign,cRLSign" \
  -out ca.pem

# sign NAME CN EXTENSIONS: NAME.key and a NAME.pem signed by the CA
sign() {
  key "$1.key"
  openssl req -new -key "$1.key" -subj "/CN=$2" -out "$1.csr"
  openssl x509 -req -in "$1.csr" -CA ca.pem -CAkey ca.key -CAcreateserial -days 825 \
    -extfile <(printf '%s\n' "basicConstraints=CA:FALSE" "$3") -out "$1.pem" 2>/dev/null
  rm "$1.csr"
}

sign router "${names[0]}" "subjectAltName=$san
extendedKeyUsage=serverAuth,clientAuth"
sign client "uav-oran client" "extendedKeyUsage=clientAuth"
rm -f ca.srl
echo "wrote $dir: ca.pem ca.key router.pem router.key client.pem client.key (router names: $san)"
