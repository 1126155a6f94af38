# uav-oran as containers: a Zenoh router, PostgreSQL, and one container per service, each
# configured through UAVORAN_* variables: each reads its own settings class (docs/services.md).
#   docker compose up --build                       # dashboard and API on http://localhost:8000
#   docker compose up --build --scale uav-oru=3     # three UAV agents (ids uav-<container id>)
# Zenoh clients must log in (user/password), one user per role: sdl, rapp, xapp, uav (every
# UAV replica) and uavoran (a person's read-only tools: uavoran watch). The router accepts the
# user:password lines of the compose secret zenoh_users ($ZENOH_USERS_FILE, default
# deploy/zenoh/users.txt) and holds each user to its role (access control in
# deploy/zenoh/router.json5). The defaults are public: change them before the router's port
# 7447 is reachable by anyone else, e.g.
#   mkdir -p ~/.config/uavoran && : > ~/.config/uavoran/zenoh_users
#   for role in sdl rapp xapp uav; do p=$(openssl rand -hex 24)
#     echo "$role:$p" >> ~/.config/uavoran/zenoh_users
#     echo "ZENOH_$(echo $role | tr a-z A-Z)_PASSWORD=$p" >> .env; done  # .env: read by compose
#   echo "uavoran:$(openssl rand -hex 24)" >> ~/.config/uavoran/zenoh_users
#   echo "ZENOH_USERS_FILE=$HOME/.config/uavoran/zenoh_users" >> .env
name: uav-oran

x-service: &service
  image: uav-oran:latest
  build: .
  restart: unless-stopped

x-zenoh-client: &zenoh-client
  UAVORAN_ZENOH_MODE: client
  UAVORAN_ZENOH_CONNECT: tcp/zenoh:7447
  UAVORAN_LOG_LEVEL: INFO

x-healthcheck: &healthcheck
  interval: 10s
  timeout: 10s
  retries: 5
  start_period: 60s

services:
  zenoh:
    image: eclipse/zenoh:1.10.2
    command: ["-c", "/etc/zenoh/router.json5"]
    volumes:
      - ./deploy/zenoh/router.json5:/etc/zenoh/router.json5:ro
    secrets:
      - zenoh_users # /run/secrets/zenoh_users: the user:password lines the router accepts
    ports:
      - "7447:7447"
    restart: unless-stopped
    healthcheck:
      # the router's REST plugin (port 8000 inside the container) answers its admin space
      test: ["CMD", "wget", "-q", "-O", "/dev/null", "http://127.0.0.1:8000/@/*/router"]
      <<: *healthcheck
      start_period: 10s

  postgres:
    image: postgres:16-alpine
    environment:
      POSTGRES_USER: uavoran
      POSTGRES_PASSWORD: uavoran
      POSTGRES_DB: uavoran
    volumes:
      - pgdata:/var/lib/postgresql/data
    restart: unless-stopped
    healthcheck:
      test: ["CMD", "pg_isready", "-U", "uavoran", "-d", "uavoran"]
      <<: *healthcheck
      start_period: 10s

  shared-data-layer:
    <<: *service
    command: ["serve", "sdl"]
    environment:
      <<: *zenoh-client
      UAVORAN_ZENOH_USER: sdl
      UAVORAN_ZENOH_PASSWORD: ${ZENOH_SDL_PASSWORD:-change-me-sdl-password}
      UAVORAN_DATABASE_URL: postgresql+psycopg://uavoran:uavoran@postgres:5432/uavoran
      UAVORAN_SDL_HOST: 0.0.0.0
    ports:
      - "8002:8002"
    depends_on:
      zenoh:
        condition: service_healthy
      postgres:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "python", "-m", "services.healthcheck", "sdl"]
      <<: *healthcheck

  near-rt-ric:
    <<: *service
    command: ["serve", "xapp"]
    environment:
      <<: *zenoh-client
      UAVORAN_ZENOH_USER: xapp
      UAVORAN_ZENOH_PASSWORD: ${ZENOH_XAPP_PASSWORD:-change-me-xapp-password}
      UAVORAN_XAPP_HOST: 0.0.0.0
    ports:
      - "8001:8001"
    depends_on:
      zenoh:
        condition: service_healthy
      shared-data-layer:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "python", "-m", "services.healthcheck", "xapp"]
      <<: *healthcheck

  non-rt-ric:
    <<: *service
    command: ["serve", "rapp"]
    environment:
      <<: *zenoh-client
      UAVORAN_ZENOH_USER: rapp
      UAVORAN_ZENOH_PASSWORD: ${ZENOH_RAPP_PASSWORD:-change-me-rapp-password}
      UAVORAN_RAPP_HOST: 0.0.0.0
      # bearer token of POST /v1/missions and /v1/trainings; empty: generated on the first
      # start into /home/uavoran/data/api_token (docker compose exec non-rt-ric cat ...)
      UAVORAN_API_TOKEN: ${UAVORAN_API_TOKEN:-}
      UAVORAN_RAPP_BOOTSTRAP: "true"
      UAVORAN_RAPP_BOOTSTRAP_EPISODES: "1200"
      # empty: trainings in the rApp's worker process; ray-head:6379 with --profile ray: on
      # the Ray cluster (UAVORAN_RAY_ADDRESS=ray-head:6379 docker compose --profile ray up)
      UAVORAN_RAY_ADDRESS: ${UAVORAN_RAY_ADDRESS:-}
      RAY_AUTH_TOKEN_PATH: /run/secrets/ray_auth_token
    secrets:
      - ray_auth_token
    ports:
      - "8000:8000"
    depends_on:
      zenoh:
        condition: service_healthy
      shared-data-layer:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "python", "-m", "services.healthcheck", "rapp"]
      <<: *healthcheck

  uav-oru:
    # scalable (--scale uav-oru=N): no container name, no host port; each replica's id is
    # uav-<its host name>, which is its container id
    <<: *service
    command: ["serve", "uav"]
    environment:
      <<: *zenoh-client
      UAVORAN_ZENOH_USER: uav
      UAVORAN_ZENOH_PASSWORD: ${ZENOH_UAV_PASSWORD:-change-me-uav-password}
      UAVORAN_UAV_ID: uav-{hostname}
    depends_on:
      zenoh:
        condition: service_healthy
      shared-data-layer:
        condition: service_healthy
      near-rt-ric:
        condition: service_healthy
    healthcheck:
      # its liveliness token oran/v1/uav/{uav_id}/alive is up on the router
      test: ["CMD", "python", "-m", "services.healthcheck", "uav"]
      <<: *healthcheck

  # Optional (docker compose --profile ray up -d): a Ray cluster for the studies and the
  # rApp's trainings, a head and a worker (--scale ray-worker=N for more). They share the
  # token of the secret ray_auth_token ($RAY_AUTH_TOKEN_FILE, default deploy/ray/auth_token:
  # public, so replace it, e.g. with `ray get-auth-token --generate`, before 6379 is reachable).
  # A study on it: docker compose exec ray-head uavoran experiment transfer --seeds 5 \
  #   --address ray-head:6379 --out /home/uavoran/data/transfer
  ray-head:
    <<: *service
    profiles: ["ray"]
    entrypoint: ["ray"]
    command: ["start", "--head", "--port=6379", "--num-cpus=2", "--include-dashboard=false", "--block"]
    environment:
      RAY_AUTH_TOKEN_PATH: /run/secrets/ray_auth_token
    secrets:
      - ray_auth_token
    ports:
      - "6379:6379"
    healthcheck:
      # the head's GCS answers
      test: ["CMD", "ray", "health-check", "--address", "127.0.0.1:6379"]
      <<: *healthcheck
      start_period: 20s

  ray-worker:
    <<: *service
    profiles: ["ray"]
    entrypoint: ["ray"]
    command: ["start", "--address=ray-head:6379", "--num-cpus=2", "--block"]
    environment:
      RAY_AUTH_TOKEN_PATH: /run/secrets/ray_auth_token
    secrets:
      - ray_auth_token
    depends_on:
      ray-head:
        condition: service_healthy
    healthcheck:
      # the cluster it joined answers
      test: ["CMD", "ray", "health-check", "--address", "ray-head:6379"]
      <<: *healthcheck
      start_period: 20s

volumes:
  pgdata:

secrets:
  zenoh_users:
    file: ${ZENOH_USERS_FILE:-./deploy/zenoh/users.txt}
  ray_auth_token:
    file: ${RAY_AUTH_TOKEN_FILE:-./deploy/ray/auth_token}
