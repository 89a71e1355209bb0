# Two "hosts" on one Docker network, as in docs/operations.md:
#   host A = router-a + world      (the world shares router-a's network namespace)
#   host B = router-b + 3 agents   (`zenfleet spawn` shares router-b's network namespace)
# Every client dials tcp/127.0.0.1:7447 (deploy/client.json5), i.e. the router of its own
# "host"; router-b links to router-a. Plain TCP: for mTLS + access control mount the configs
# and certificates made by deploy/make-configs.py and deploy/tls/make-certs.sh instead.
#
#   docker compose -f deploy/compose.yaml up --build
#   docker compose -f deploy/compose.yaml run --rm operator fleet
name: zenfleet

x-zenfleet: &zenfleet
  build: { context: .., dockerfile: deploy/Dockerfile }
  image: zenfleet:latest
  init: true          # signals reach zenfleet, which stops its children cleanly
  stop_signal: SIGTERM

services:
  router-a:
    <<: *zenfleet
    command: ["router", "--zenoh-config", "/app/deploy/router.json5"]
    restart: always

  world:
    <<: *zenfleet
    network_mode: "service:router-a"
    depends_on: [router-a]
    command: ["world", "--scenario", "default", "--zenoh-config", "/app/deploy/client.json5"]
    restart: on-failure

  router-b:
    <<: *zenfleet
    command:
      ["router", "--zenoh-config", "/app/deploy/router.json5", "--connect", "tcp/router-a:7447"]
    restart: always

  agents-b:
    <<: *zenfleet
    network_mode: "service:router-b"
    depends_on: [router-b]
    # Ids a1..a3: the slots of the built-in default scenario.
    command: ["spawn", "--count", "3", "--zenoh-config", "/app/deploy/client.json5"]
    restart: on-failure

  operator:
    <<: *zenfleet
    network_mode: "service:router-a"
    profiles: ["tools"]
    command: ["operator", "--zenoh-config", "/app/deploy/client.json5", "fleet"]
