# The paper's split on one host: a workstation that plans and a robot capped
# like a Khepera III's KoreBot II (128 MB).  Run the forklift job and stop
# when the robot is done, with the robot's exit status:
#   docker compose up --build --abort-on-container-exit --exit-code-from robot
# and against the real SHOP2 under SBCL (SHOP2's sources mounted from the host):
#   docker compose --profile sbcl up --build --abort-on-container-exit --exit-code-from robot-sbcl robot-sbcl
# and through HAProxy in front of two workstation replicas (deploy/haproxy/haproxy.cfg):
#   docker compose --profile replicas up --build --abort-on-container-exit --exit-code-from robot-replicas robot-replicas
# and over TLS with client certificates and per-robot tokens (make them first with
# deploy/tls/make-certs.sh; see "Running on a real network" in the README):
#   docker compose --profile tls up --build --abort-on-container-exit --exit-code-from robot-tls robot-tls
# (plain `docker compose up` leaves the workstation running after the job).
# Every service that runs the project's image can build it.
services:
  workstation:
    build:
      context: .
      target: base
    image: khepera-shop:latest
    command: ["workstation", "--host", "0.0.0.0", "--port", "7777", "--planner", "embedded"]
    expose:
      - "7777"

  robot:
    build:
      context: .
      target: base
    image: khepera-shop:latest
    depends_on:
      - workstation
    command:
      - robot
      - --map
      - forklift
      - --workstation
      - workstation:7777
      - --task
      - (unload robot1 block1 node11)
      - --mem-limit
      - 128M
    mem_limit: 128m
    memswap_limit: 128m

  workstation-sbcl:
    profiles: ["sbcl"]
    build:
      context: .
      target: sbcl
    image: khepera-shop-sbcl:latest
    command: ["workstation", "--host", "0.0.0.0", "--port", "7777", "--planner", "sbcl", "--shop2-home", "/opt/shop2"]
    environment:
      SHOP2_HOME: /opt/shop2
    volumes:
      - ${SHOP2_HOME:-../shared/third_party/shop2}:/opt/shop2:ro
    expose:
      - "7777"

  robot-sbcl:
    profiles: ["sbcl"]
    build:
      context: .
      target: base
    image: khepera-shop:latest
    depends_on:
      - workstation-sbcl
    command:
      - robot
      - --map
      - forklift
      - --workstation
      - workstation-sbcl:7777
      - --task
      - (unload robot1 block1 node11)
      - --mem-limit
      - 128M
    mem_limit: 128m
    memswap_limit: 128m

  # Two replicas behind HAProxy: any replica can answer any request, and a
  # robot whose replica dies asks a live one again with the same :id.
  workstation-1:
    profiles: ["replicas"]
    build:
      context: .
      target: base
    image: khepera-shop:latest
    # Behind HAProxy every robot has the proxy's address: no per-address cap here.
    command: ["workstation", "--host", "0.0.0.0", "--port", "7777", "--planner", "embedded",
              "--max-connections-per-host", "0"]
    expose:
      - "7777"
    healthcheck:
      test: ["CMD", "python", "-m", "clamr", "send", "127.0.0.1:7777", "(QUERY :sender compose :id health :action STATUS)"]
      interval: 5s
      timeout: 3s
      retries: 3

  workstation-2:
    profiles: ["replicas"]
    build:
      context: .
      target: base
    image: khepera-shop:latest
    # Behind HAProxy every robot has the proxy's address: no per-address cap here.
    command: ["workstation", "--host", "0.0.0.0", "--port", "7777", "--planner", "embedded",
              "--max-connections-per-host", "0"]
    expose:
      - "7777"
    healthcheck:
      test: ["CMD", "python", "-m", "clamr", "send", "127.0.0.1:7777", "(QUERY :sender compose :id health :action STATUS)"]
      interval: 5s
      timeout: 3s
      retries: 3

  haproxy:
    profiles: ["replicas"]
    image: haproxy:2.6
    volumes:
      - ./deploy/haproxy/haproxy.cfg:/usr/local/etc/haproxy/haproxy.cfg:ro
    depends_on:
      workstation-1:
        condition: service_healthy
      workstation-2:
        condition: service_healthy
    ports:
      - "7777:7777"

  robot-replicas:
    profiles: ["replicas"]
    build:
      context: .
      target: base
    image: khepera-shop:latest
    depends_on:
      - haproxy
    command:
      - robot
      - --map
      - forklift
      - --workstation
      - haproxy:7777
      - --task
      - (unload robot1 block1 node11)
      - --mem-limit
      - 128M
    mem_limit: 128m
    memswap_limit: 128m

  # The link made private: TLS with client certificates, and a token per robot.
  # Certificates come read-only from a volume (deploy/tls/make-certs.sh fills
  # ${KHEPERA_TLS_DIR:-./deploy/tls/out}); the fleet's tokens file is the
  # workstation's secret, and robot1 gets only its own token (robot1.token).
  workstation-tls:
    profiles: ["tls"]
    build:
      context: .
      target: base
    image: khepera-shop:latest
    command: ["workstation", "--host", "0.0.0.0", "--port", "7777", "--planner", "embedded",
              "--tls-cert", "/run/tls/workstation.pem", "--tls-key", "/run/tls/workstation.key",
              "--tls-client-ca", "/run/tls/ca.pem", "--tokens", "/run/secrets/tokens"]
    volumes:
      - ${KHEPERA_TLS_DIR:-./deploy/tls/out}:/run/tls:ro
    secrets:
      - tokens
    expose:
      - "7777"

  robot-tls:
    profiles: ["tls"]
    build:
      context: .
      target: base
    image: khepera-shop:latest
    depends_on:
      - workstation-tls
    command:
      - robot
      - --map
      - forklift
      - --workstation
      - workstation-tls:7777
      - --task
      - (unload robot1 block1 node11)
      - --mem-limit
      - 128M
      - --tls-ca
      - /run/tls/ca.pem
      - --tls-cert
      - /run/tls/robot1.pem
      - --tls-key
      - /run/tls/robot1.key
      - --token-file
      - /run/secrets/robot1_token
    volumes:
      - ${KHEPERA_TLS_DIR:-./deploy/tls/out}:/run/tls:ro
    secrets:
      - robot1_token
    mem_limit: 128m
    memswap_limit: 128m

secrets:
  # The fleet's tokens, for the workstation only; each robot gets its own token file.
  tokens:
    file: ${KHEPERA_TLS_DIR:-./deploy/tls/out}/tokens
  robot1_token:
    file: ${KHEPERA_TLS_DIR:-./deploy/tls/out}/robot1.token
