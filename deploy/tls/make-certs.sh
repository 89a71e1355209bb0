#!/usr/bin/env bash
# Make the fleet's certificate authority and one certificate per identity, with openssl.
#
#   deploy/tls/make-certs.sh OUT_DIR NAME[=SAN,SAN...] ...
#
# OUT_DIR/ca.pem + ca-key.pem   the fleet CA (made once; reused when it already exists)
# OUT_DIR/NAME.pem + NAME-key.pem   a certificate with CN=NAME, signed by the CA
#
# The CN is the identity the routers' access control sees (`cert_common_names`), so name
# routers router-<host>, the world `world`, the operator `operator`, each agent by its id.
# SANs are the names and addresses clients dial (a router's hostname, its IP, 127.0.0.1,
# localhost); an entry made of digits and dots (or containing ':') is an IP SAN, anything
# else a DNS SAN. Clients need no SAN. Keys are ECDSA P-256 (PKCS#8), valid 825 days.
#
# Example for a fleet on three hosts:
#   deploy/tls/make-certs.sh /etc/zenfleet/tls \
#     router-a=host-a,10.0.0.1,127.0.0.1,localhost router-b=host-b,10.0.0.2,127.0.0.1,localhost \
#     world operator b1 b2 b3
set -euo pipefail

if (($# < 2)); then
  echo "usage: $0 OUT_DIR NAME[=SAN,SAN...] ..." >&2
  exit 2
fi
out=$1
shift
mkdir -p "$out"
umask 077
days=825

if [[ ! -s "$out/ca.pem" || ! -s "$out/ca-key.pem" ]]; then
  openssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -out "$out/ca-key.pem" 2>/dev/null
  openssl req -x509 -new -key "$out/ca-key.pem" -sha256 -days "$days" \
    -subj "/O=zenfleet/CN=zenfleet CA" \
    -addext "basicConstraints=critical,CA:TRUE" \
    -addext "keyUsage=critical,keyCertSign,cRLSign" \
    -out "$out/ca.pem"
  chmod 644 "$out/ca.pem"
fi

for spec in "$@"; do
  name=${spec%%=*}
  sans=""
  [[ "$spec" == *=* ]] && sans=${spec#*=}
  if [[ ! "$name" =~ ^[A-Za-z0-9_.-]{1,64}$ ]]; then
    echo "$0: invalid identity name '$name' (use 1 to 64 of A-Z a-z 0-9 _ . -)" >&2
    exit 2
  fi
  alt="DNS:$name"
  IFS=',' read -r -a entries <<<"$sans"
  for entry in "${entries[@]}"; do
    [[ -z "$entry" ]] && continue
    if [[ "$entry" =~ ^[0-9.]+$ || "$entry" == *:* ]]; then
      alt+=",IP:$entry"
    else
      alt+=",DNS:$entry"
    fi
  done
  ext=$(mktemp)
  trap 'rm -f "$ext"' EXIT
  cat >"$ext" <<CONF
basicConstraints=critical,CA:FALSE
keyUsage=critical,digitalSignature,keyEncipherment
extendedKeyUsage=serverAuth,clientAuth
subjectAltName=$alt
CONF
  openssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -out "$out/$name-key.pem" 2>/dev/null
  openssl req -new -key "$out/$name-key.pem" -subj "/O=zenfleet/CN=$name" -out "$out/$name.csr"
  openssl x509 -req -in "$out/$name.csr" -CA "$out/ca.pem" -CAkey "$out/ca-key.pem" \
    -CAcreateserial -sha256 -days "$days" -extfile "$ext" -out "$out/$name.pem" 2>/dev/null
  rm -f "$out/$name.csr" "$ext"
  chmod 644 "$out/$name.pem"
  echo "$out/$name.pem (CN=$name, SAN $alt)"
done
