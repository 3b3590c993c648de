# One master and N workers on one Docker host (see deploy/README.md), from deploy/:
#   echo "EANT_TOKEN=$(openssl rand -hex 32)" > eant.env
#   docker compose -p eant up -d --build --scale worker=4
# The master's run directory is the `run` volume, and the master is started with
# --continue, so `docker compose -p eant restart master` resumes the run from its
# checkpoint. (No top-level `name:`, so that docker-compose 1.x reads the file too.)

x-image: &image
  image: eant-cluster:${EANT_IMAGE_TAG:-latest}
  build:
    context: ..
    dockerfile: deploy/Dockerfile
  # The token, as EANT_TOKEN; not committed (deploy/eant.env is in .gitignore).
  env_file: eant.env
  environment:
    RUST_LOG: ${EANT_LOG:-info}

services:
  master:
    <<: *image
    command:
      - master
      - run
      - --continue
      - --workers
      - "0"
      - --listen
      - 0.0.0.0:50051
      - --config
      - /usr/share/eant/experiments/${EANT_EXPERIMENT:-quick}.toml
      - --out
      - /var/lib/eant/run
      - --log-format
      - json
    volumes:
      - run:/var/lib/eant
    # Workers on other machines reach the master here; loopback only unless
    # EANT_PUBLISH is set (e.g. 0.0.0.0), since the traffic is plaintext without TLS.
    ports:
      - ${EANT_PUBLISH:-127.0.0.1}:${EANT_PORT:-50051}:50051
    healthcheck:
      # `status` presents EANT_TOKEN from the environment.
      test: ["CMD", "eant-master", "status", "--master", "http://127.0.0.1:50051"]
      interval: 10s
      timeout: 5s
      retries: 3
      start_period: 30s
    # A finished run exits 0 and stays down; a crash is restarted and continues.
    restart: on-failure
    # SIGTERM ends the run after the last finished generation; workers leave first.
    stop_grace_period: 60s

  worker:
    <<: *image
    command: ["worker", "--master", "http://master:50051", "--log-format", "json"]
    depends_on:
      - master
    restart: on-failure
    # SIGTERM: a worker finishes the jobs it holds before it leaves; allow the longest
    # job of the experiment (minutes for the paper's settings).
    stop_grace_period: 10m

volumes:
  run:
