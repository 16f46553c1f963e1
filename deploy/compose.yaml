# GeoNav on one Docker host: the Zenoh router, the five services and scalable perception workers.
#
#   geonav secrets --out deploy/secrets          # tokens, Zenoh logins, stack CA + certificates, once (git-ignored)
#   docker compose -f deploy/compose.yaml --env-file deploy/secrets/compose.env up -d --build \
#       --scale perception-worker=4
#   curl -H "Authorization: Bearer $(grep -Po '^GEONAV_API_TOKEN=\K.*' deploy/secrets/compose.env)" \
#       http://127.0.0.1:8105/v1/episodes
#
# The bus is authenticated and encrypted: the router loads deploy/secrets/router-acl.json5 (the
# per-role ACL of deploy/zenoh/auth/router-acl.json5, on mutual TLS) and each process logs in as its
# role with its ZENOH_PASSWORD_<ROLE> and presents its own certificate (deploy/secrets/tls/); a
# session without both is refused (docs/reliability.md, "Trust model"). Workers scale without fixed
# ids, so they share the perception-worker login and certificate here (Kubernetes gives each its own).
#
# GPU workers (NVIDIA container toolkit; model directories under ${MODELS_DIR:-./models}):
#   docker compose -f deploy/compose.yaml --profile gpu up -d --scale perception-worker=0 --scale perception-worker-gpu=2
#
# The reasoner's LLM through vLLM (the gpu profile's `vllm` service; weights in ${MODELS_DIR}/reasoner,
# a from_pretrained directory of an image-text-to-text chat model; nothing is downloaded):
#   GEONAV_REASONER_BACKEND=llm GEONAV_REASONER_LLM_BASE_URL=http://vllm:8000/v1 \
#   GEONAV_REASONER_LLM_MODEL=geonav-reasoner docker compose -f deploy/compose.yaml --profile gpu up -d
#
# Two orchestrator replicas on one PostgreSQL (`--profile scale`): the official postgres image with its
# data on the `pgdata` volume, and `orchestrator-2` beside `orchestrator`, on its own port (API2_PUBLISH,
# 127.0.0.1:8106): any replica answers any request; each episode is run by one replica under a lease
# in the database (deploy/README.md §4.1). Both replicas read ORCHESTRATOR_DATABASE_URL:
#   export POSTGRES_PASSWORD=$(openssl rand -hex 24)
#   export ORCHESTRATOR_DATABASE_URL=postgresql://geonav:$POSTGRES_PASSWORD@postgres:5432/geonav
#   docker compose -f deploy/compose.yaml --env-file deploy/secrets/compose.env --profile scale up -d
# Without it `orchestrator` stays on its SQLite file and `orchestrator-2` cannot log in (its /health
# says so). Memory likewise: with MEMORY_DATABASE_URL (the same database will do; memory's tables are
# memory_*) `memory` and `memory-2` share their log in it, each serving the episodes it holds a
# lease on and forwarding HTTP asks for the other's to it (deploy/README.md §4.2); without it
# `memory` stays on its SQLite file and `memory-2` cannot log in and exits saying so. The simulator
# likewise on the same MEMORY_DATABASE_URL (its tables are sim_*): `simulator` and `simulator-2` log
# each episode's create body and actions there, only the owner answers a step over Zenoh, and an HTTP
# ask for the other's episode is forwarded to it; without it `simulator` keeps its episodes in
# memory and `simulator-2` cannot log in (its /health says so).
#
# Settings are environment variables only (deploy/README.md lists every one). Every service binds
# 0.0.0.0 inside its container and reaches the router at tls/router:7447 (mutual TLS); only the orchestrator's
# API (and the router, for linking other hosts) is published, on 127.0.0.1 unless you say otherwise.
# Interpolated variables that are not GEONAV settings: IMAGE, GPU_IMAGE, API_PUBLISH, ROUTER_PUBLISH,
# MODELS_DIR, VLLM_IMAGE, SECRETS_GID (the group the containers read the secrets with),
# ZENOH_PASSWORD_<ROLE> (GEONAV_ZENOH_PASSWORD of that role's processes), and for the scale profile
# POSTGRES_PASSWORD, ORCHESTRATOR_DATABASE_URL, MEMORY_DATABASE_URL, API2_PUBLISH and POSTGRES_IMAGE.

name: geonav

x-service: &service
  image: ${IMAGE:-geonav:0.1.0}
  build:
    context: ..
    dockerfile: deploy/Dockerfile
  init: true  # reaps children and forwards SIGTERM; every process also handles SIGTERM itself
  # The files `geonav secrets` makes are bind-mounted with their host owner and mode (0640): the
  # containers' uid 10001 reads them as a member of the host user's group.
  group_add: ["${SECRETS_GID:?run geonav secrets and pass --env-file deploy/secrets/compose.env}"]
  restart: unless-stopped
  stop_grace_period: 15s

# Every link to the router is mutual TLS: the stack CA and each process's own key and certificate
# (made by `geonav secrets` into deploy/secrets/tls/, mounted read-only at /etc/geonav/tls).
x-bus: &bus
  GEONAV_ZENOH_ENDPOINT: tls/router:7447
  GEONAV_ZENOH_TLS_ROOT_CA: /etc/geonav/tls/ca.pem
  GEONAV_ZENOH_TLS_CERTIFICATE: /etc/geonav/tls/tls.crt
  GEONAV_ZENOH_TLS_PRIVATE_KEY: /etc/geonav/tls/tls.key

# GEONAV_STACK_TOKEN on each HTTP service is the internal APIs' bearer: a service bound to 0.0.0.0
# refuses to start without it, and the orchestrator sends it to the others (docs/reliability.md,
# "Trust model"). Only the orchestrator's port is published, on loopback.

x-healthy: &healthy
  interval: 5s
  timeout: 3s
  retries: 6
  start_period: 300s  # failures only count after it; the first 200 from /health ends it early

# What every orchestrator replica shares: its login, tokens and the services it drives.
# What every memory replica shares (the scale profile runs two).
x-memory-env: &memory-env
  GEONAV_MEMORY_HOST: 0.0.0.0
  GEONAV_ZENOH_USER: memory
  GEONAV_ZENOH_PASSWORD: ${ZENOH_PASSWORD_MEMORY:?run geonav secrets and pass --env-file deploy/secrets/compose.env}
  GEONAV_STACK_TOKEN: ${GEONAV_STACK_TOKEN:?set GEONAV_STACK_TOKEN (the internal APIs bearer) to a long random string}
  GEONAV_MEMORY_DATA_DIR: /var/lib/geonav/data

x-orchestrator-env: &orchestrator-env
  GEONAV_ORCHESTRATOR_HOST: 0.0.0.0
  GEONAV_ZENOH_USER: orchestrator
  GEONAV_ZENOH_PASSWORD: ${ZENOH_PASSWORD_ORCHESTRATOR:?run geonav secrets and pass --env-file deploy/secrets/compose.env}
  GEONAV_STACK_TOKEN: ${GEONAV_STACK_TOKEN:?set GEONAV_STACK_TOKEN (the internal APIs bearer) to a long random string}
  # Required: the orchestrator refuses a non-loopback bind without a token.
  GEONAV_API_TOKEN: ${GEONAV_API_TOKEN:?set GEONAV_API_TOKEN to a long random string, e.g. the output of openssl rand -hex 32}
  GEONAV_ORCHESTRATOR_DATA_DIR: /var/lib/geonav/data
  GEONAV_ORCHESTRATOR_SIMULATOR_URL: http://simulator:8101
  GEONAV_ORCHESTRATOR_PERCEPTION_URL: http://perception:8102
  GEONAV_ORCHESTRATOR_MEMORY_URL: http://memory:8103
  GEONAV_ORCHESTRATOR_REASONER_URL: http://reasoner:8104

services:
  router:
    <<: *service
    command: ["serve", "router"]
    environment:
      GEONAV_ROUTER_LISTEN: '["tls/0.0.0.0:7447"]'  # mutual TLS only (router-acl.json5: enable_mtls)
      GEONAV_ROUTER_CONFIG_FILE: /run/geonav/router-acl.json5
      GEONAV_ROUTER_INSTANCE_ID: router
    volumes:  # made by `geonav secrets`; read-only, outside the image
      - ./secrets/router-acl.json5:/run/geonav/router-acl.json5:ro
      - ./secrets/zenoh-users.txt:/run/geonav/zenoh-users.txt:ro
      - ./secrets/tls/ca.pem:/etc/geonav/tls/ca.pem:ro
      - ./secrets/tls/router.pem:/etc/geonav/tls/tls.crt:ro
      - ./secrets/tls/router.key:/etc/geonav/tls/tls.key:ro
    ports:
      # Published for routers on other hosts (deploy/README.md, multi-host); loopback by default.
      - "${ROUTER_PUBLISH:-127.0.0.1:7447}:7447"
    healthcheck:
      test: ["CMD", "python", "-c", "import socket; socket.create_connection(('127.0.0.1', 7447), 2).close()"]
      <<: *healthy
      start_period: 30s

  simulator:
    <<: *service
    command: ["serve", "simulator"]
    environment:
      <<: *bus
      GEONAV_SIMULATOR_HOST: 0.0.0.0
      GEONAV_ZENOH_USER: simulator
      GEONAV_ZENOH_PASSWORD: ${ZENOH_PASSWORD_SIMULATOR:?run geonav secrets and pass --env-file deploy/secrets/compose.env}
      GEONAV_STACK_TOKEN: ${GEONAV_STACK_TOKEN:?set GEONAV_STACK_TOKEN (the internal APIs bearer) to a long random string}
      GEONAV_SIMULATOR_DATA_DIR: /var/lib/geonav/data
      # episodes in this process only, unless the scale profile's shared database is named
      GEONAV_SIMULATOR_DATABASE_URL: ${MEMORY_DATABASE_URL:-}
      GEONAV_SIMULATOR_ADVERTISE_URL: http://simulator:8101  # where simulator-2 forwards asks for this one's episodes
    volumes:
      - ./secrets/tls/ca.pem:/etc/geonav/tls/ca.pem:ro
      - ./secrets/tls/simulator.pem:/etc/geonav/tls/tls.crt:ro
      - ./secrets/tls/simulator.key:/etc/geonav/tls/tls.key:ro
      - data:/var/lib/geonav/data
    depends_on:
      router: {condition: service_healthy}
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8101/health', timeout=2)"]
      <<: *healthy

  perception:
    <<: *service
    command: ["serve", "perception"]
    environment:
      <<: *bus
      GEONAV_PERCEPTION_HOST: 0.0.0.0
      GEONAV_ZENOH_USER: perception
      GEONAV_ZENOH_PASSWORD: ${ZENOH_PASSWORD_PERCEPTION:?run geonav secrets and pass --env-file deploy/secrets/compose.env}
      GEONAV_STACK_TOKEN: ${GEONAV_STACK_TOKEN:?set GEONAV_STACK_TOKEN (the internal APIs bearer) to a long random string}
      GEONAV_PERCEPTION_DATA_DIR: /var/lib/geonav/data
    volumes:
      - ./secrets/tls/ca.pem:/etc/geonav/tls/ca.pem:ro
      - ./secrets/tls/perception.pem:/etc/geonav/tls/tls.crt:ro
      - ./secrets/tls/perception.key:/etc/geonav/tls/tls.key:ro
      - data:/var/lib/geonav/data
    depends_on:
      router: {condition: service_healthy}
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8102/health', timeout=2)"]
      <<: *healthy
      start_period: 900s  # healthy once a worker is live, and GPU workers take minutes to load

  memory:
    <<: *service
    command: ["serve", "memory"]
    environment:
      <<: [*bus, *memory-env]
      # its SQLite file on the state volume, unless the scale profile's shared database is named
      GEONAV_MEMORY_DB_PATH: /var/lib/geonav/state/memory.sqlite
      GEONAV_MEMORY_DATABASE_URL: ${MEMORY_DATABASE_URL:-}
      GEONAV_MEMORY_ADVERTISE_URL: http://memory:8103  # where memory-2 forwards asks for this one's episodes
    volumes:
      - ./secrets/tls/ca.pem:/etc/geonav/tls/ca.pem:ro
      - ./secrets/tls/memory.pem:/etc/geonav/tls/tls.crt:ro
      - ./secrets/tls/memory.key:/etc/geonav/tls/tls.key:ro
      - data:/var/lib/geonav/data
      - state:/var/lib/geonav/state
    depends_on:
      router: {condition: service_healthy}
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8103/health', timeout=2)"]
      <<: *healthy

  reasoner:
    <<: *service
    command: ["serve", "reasoner"]
    environment:
      <<: *bus
      GEONAV_REASONER_HOST: 0.0.0.0
      GEONAV_ZENOH_USER: reasoner
      GEONAV_ZENOH_PASSWORD: ${ZENOH_PASSWORD_REASONER:?run geonav secrets and pass --env-file deploy/secrets/compose.env}
      GEONAV_STACK_TOKEN: ${GEONAV_STACK_TOKEN:?set GEONAV_STACK_TOKEN (the internal APIs bearer) to a long random string}
      GEONAV_REASONER_DATA_DIR: /var/lib/geonav/data
      GEONAV_REASONER_BACKEND: ${GEONAV_REASONER_BACKEND:-offline}
      # Passed through only when set in the shell (an unset key is left out of the container).
      GEONAV_REASONER_LLM_BASE_URL:
      GEONAV_REASONER_LLM_MODEL:
      GEONAV_REASONER_LLM_API_KEY:
    volumes:
      - ./secrets/tls/ca.pem:/etc/geonav/tls/ca.pem:ro
      - ./secrets/tls/reasoner.pem:/etc/geonav/tls/tls.crt:ro
      - ./secrets/tls/reasoner.key:/etc/geonav/tls/tls.key:ro
      - data:/var/lib/geonav/data
    depends_on:
      router: {condition: service_healthy}
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8104/health', timeout=2)"]
      <<: *healthy

  orchestrator:
    <<: *service
    command: ["serve", "orchestrator"]
    environment:
      <<: [*bus, *orchestrator-env]
      # its SQLite file on the state volume, unless the scale profile's shared database is named
      GEONAV_ORCHESTRATOR_DATABASE_URL: ${ORCHESTRATOR_DATABASE_URL:-sqlite:///var/lib/geonav/state/orchestrator.sqlite}
    ports:
      - "${API_PUBLISH:-127.0.0.1:8105}:8105"
    volumes:
      - ./secrets/tls/ca.pem:/etc/geonav/tls/ca.pem:ro
      - ./secrets/tls/orchestrator.pem:/etc/geonav/tls/tls.crt:ro
      - ./secrets/tls/orchestrator.key:/etc/geonav/tls/tls.key:ro
      - data:/var/lib/geonav/data
      - state:/var/lib/geonav/state
    depends_on:
      router: {condition: service_healthy}
      simulator: {condition: service_healthy}
      perception: {condition: service_healthy}
      memory: {condition: service_healthy}
      reasoner: {condition: service_healthy}
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8105/health', timeout=2)"]
      <<: *healthy

  # The second replica (`--profile scale`): the same process under its own owner name, on its own
  # port, on the database both replicas share. Its default DSN cannot log in and names the variable.
  orchestrator-2:
    <<: *service
    profiles: ["scale"]
    command: ["serve", "orchestrator"]
    environment:
      <<: [*bus, *orchestrator-env]
      GEONAV_ORCHESTRATOR_OWNER_ID: orchestrator-2  # `orchestrator` keeps the default owner name, orchestrator
      GEONAV_ORCHESTRATOR_DATABASE_URL: ${ORCHESTRATOR_DATABASE_URL:-postgresql://set-ORCHESTRATOR_DATABASE_URL@postgres:5432/geonav}
    ports:
      - "${API2_PUBLISH:-127.0.0.1:8106}:8105"
    volumes:
      - ./secrets/tls/ca.pem:/etc/geonav/tls/ca.pem:ro
      - ./secrets/tls/orchestrator.pem:/etc/geonav/tls/tls.crt:ro
      - ./secrets/tls/orchestrator.key:/etc/geonav/tls/tls.key:ro
      - data:/var/lib/geonav/data
    depends_on:
      router: {condition: service_healthy}
      simulator: {condition: service_healthy}
      perception: {condition: service_healthy}
      memory: {condition: service_healthy}
      reasoner: {condition: service_healthy}
      postgres: {condition: service_healthy}
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8105/health', timeout=2)"]
      <<: *healthy

  # The second memory replica (`--profile scale`): its own owner name and address, the log both share.
  # Its default DSN cannot log in and names the variable.
  memory-2:
    <<: *service
    profiles: ["scale"]
    command: ["serve", "memory"]
    environment:
      <<: [*bus, *memory-env]
      GEONAV_MEMORY_OWNER_ID: memory-2  # `memory` keeps the default owner name, memory
      GEONAV_MEMORY_DATABASE_URL: ${MEMORY_DATABASE_URL:-postgresql://set-MEMORY_DATABASE_URL@postgres:5432/geonav}
      GEONAV_MEMORY_ADVERTISE_URL: http://memory-2:8103
    volumes:
      - ./secrets/tls/ca.pem:/etc/geonav/tls/ca.pem:ro
      - ./secrets/tls/memory.pem:/etc/geonav/tls/tls.crt:ro
      - ./secrets/tls/memory.key:/etc/geonav/tls/tls.key:ro
      - data:/var/lib/geonav/data
    depends_on:
      router: {condition: service_healthy}
      postgres: {condition: service_healthy}
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8103/health', timeout=2)"]
      <<: *healthy

  # The second simulator replica (`--profile scale`): its own owner name and address, the log both
  # share, and a data volume of its own (it generates the same world from the same seed, never into
  # the directory the first one writes). Its default DSN cannot log in and names the variable.
  simulator-2:
    <<: *service
    profiles: ["scale"]
    command: ["serve", "simulator"]
    environment:
      <<: *bus
      GEONAV_SIMULATOR_HOST: 0.0.0.0
      GEONAV_ZENOH_USER: simulator
      GEONAV_ZENOH_PASSWORD: ${ZENOH_PASSWORD_SIMULATOR:?run geonav secrets and pass --env-file deploy/secrets/compose.env}
      GEONAV_STACK_TOKEN: ${GEONAV_STACK_TOKEN:?set GEONAV_STACK_TOKEN (the internal APIs bearer) to a long random string}
      GEONAV_SIMULATOR_DATA_DIR: /var/lib/geonav/data
      GEONAV_SIMULATOR_OWNER_ID: simulator-2  # `simulator` keeps the default owner name, simulator
      GEONAV_SIMULATOR_DATABASE_URL: ${MEMORY_DATABASE_URL:-postgresql://set-MEMORY_DATABASE_URL@postgres:5432/geonav}
      GEONAV_SIMULATOR_ADVERTISE_URL: http://simulator-2:8101
    volumes:
      - ./secrets/tls/ca.pem:/etc/geonav/tls/ca.pem:ro
      - ./secrets/tls/simulator.pem:/etc/geonav/tls/tls.crt:ro
      - ./secrets/tls/simulator.key:/etc/geonav/tls/tls.key:ro
      - simulator-2-data:/var/lib/geonav/data
    depends_on:
      router: {condition: service_healthy}
      postgres: {condition: service_healthy}
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8101/health', timeout=2)"]
      <<: *healthy

  # The replicas' shared database (`--profile scale`): the official image (Debian), pinned, its data
  # on a volume, reachable inside the compose network only. The image refuses to initialise without
  # POSTGRES_PASSWORD.
  postgres:
    image: ${POSTGRES_IMAGE:-postgres:17.5-bookworm}
    profiles: ["scale"]
    restart: unless-stopped
    stop_grace_period: 30s  # a clean shutdown checkpoints instead of replaying the WAL at the next start
    environment:
      POSTGRES_USER: geonav
      POSTGRES_DB: geonav
      POSTGRES_PASSWORD: ${POSTGRES_PASSWORD:-}
    volumes:
      - pgdata:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD", "pg_isready", "-h", "127.0.0.1", "-U", "geonav", "-d", "geonav"]
      interval: 5s
      timeout: 3s
      retries: 6
      start_period: 60s

  # CPU workers (classical OpenCV backend). No container_name and no published port, so
  # `--scale perception-worker=N` works; each worker's id defaults to <hostname>-<pid>, and the
  # hostname of a container is its id, so ids are unique. Workers join and leave through their
  # liveliness tokens: the dispatcher re-sends the frames of a worker that goes away.
  perception-worker:
    <<: *service
    command: ["serve", "perception-worker"]
    environment:
      <<: *bus
      GEONAV_WORKER_BACKEND: classical
      GEONAV_ZENOH_USER: perception-worker
      GEONAV_ZENOH_PASSWORD: ${ZENOH_PASSWORD_PERCEPTION_WORKER:?run geonav secrets and pass --env-file deploy/secrets/compose.env}
      GEONAV_WORKER_HOST: 0.0.0.0  # /health, /live, /metrics inside the compose network only
      GEONAV_WORKER_PORT: "8110"
      GEONAV_WORKER_TORCH_THREADS: "1"
    volumes:  # the shared worker identity: compose replicas have no ordinal (docs/reliability.md)
      - ./secrets/tls/ca.pem:/etc/geonav/tls/ca.pem:ro
      - ./secrets/tls/perception-worker.pem:/etc/geonav/tls/tls.crt:ro
      - ./secrets/tls/perception-worker.key:/etc/geonav/tls/tls.key:ro
    depends_on:
      router: {condition: service_healthy}
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8110/health', timeout=2)"]
      <<: *healthy

  # GPU workers: `--profile gpu`. Same pool as the CPU workers (run one kind at a time: mixed
  # backends would make detections depend on which worker got the frame).
  perception-worker-gpu:
    <<: *service
    image: ${GPU_IMAGE:-geonav-gpu:0.1.0}
    build:
      context: ..
      dockerfile: deploy/Dockerfile.gpu
    profiles: ["gpu"]
    command: ["serve", "perception-worker"]
    environment:
      <<: *bus
      GEONAV_WORKER_BACKEND: gdino_sam
      GEONAV_ZENOH_USER: perception-worker
      GEONAV_ZENOH_PASSWORD: ${ZENOH_PASSWORD_PERCEPTION_WORKER:?run geonav secrets and pass --env-file deploy/secrets/compose.env}
      GEONAV_WORKER_DEVICE: cuda
      GEONAV_WORKER_REQUIRE_CUDA: "true"
      GEONAV_WORKER_GDINO_DIR: /models/grounding-dino
      GEONAV_WORKER_SAM_DIR: /models/sam
      GEONAV_WORKER_BATCH_SIZE: "4"
      GEONAV_WORKER_HOST: 0.0.0.0
      GEONAV_WORKER_PORT: "8110"
    volumes:
      - ./secrets/tls/ca.pem:/etc/geonav/tls/ca.pem:ro
      - ./secrets/tls/perception-worker.pem:/etc/geonav/tls/tls.crt:ro
      - ./secrets/tls/perception-worker.key:/etc/geonav/tls/tls.key:ro
      - ${MODELS_DIR:-./models}:/models:ro
    deploy:
      resources:
        reservations:
          devices:
            - driver: nvidia
              count: 1
              capabilities: [gpu]
    depends_on:
      router: {condition: service_healthy}
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8110/health', timeout=2)"]
      <<: *healthy
      start_period: 600s  # loading two models onto the GPU

  # The reasoner's model served by vLLM's OpenAI-compatible API (`--profile gpu`); the reasoner's `llm`
  # backend talks to it when GEONAV_REASONER_LLM_BASE_URL=http://vllm:8000/v1 (see the top).
  vllm:
    image: ${VLLM_IMAGE:-vllm/vllm-openai:v0.11.0}
    profiles: ["gpu"]
    init: true
    restart: unless-stopped
    stop_grace_period: 30s
    ipc: host  # PyTorch shares tensors between vLLM's processes through /dev/shm
    command:
      - --model=/models/reasoner
      - --served-model-name=geonav-reasoner
      - --host=0.0.0.0
      - --port=8000
      - --max-model-len=16384
      - --limit-mm-per-prompt={"image":2}
      - --generation-config=vllm  # the request's sampling settings, not the checkpoint's defaults
    environment:
      HF_HUB_OFFLINE: "1"  # weights come from the mounted directory only
      TRANSFORMERS_OFFLINE: "1"
    volumes:
      - ${MODELS_DIR:-./models}/reasoner:/models/reasoner:ro
    deploy:
      resources:
        reservations:
          devices:
            - driver: nvidia
              count: 1
              capabilities: [gpu]
    healthcheck:
      test: ["CMD", "python3", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/health', timeout=2)"]
      <<: *healthy
      start_period: 900s  # loading the weights and capturing CUDA graphs

volumes:
  data: {}   # the data directory: the simulator's world (generated on first start) and other files
  state: {}  # the SQLite files of memory and the orchestrator
  pgdata: {}  # the scale profile's PostgreSQL cluster (episodes, events, results of every replica)
  simulator-2-data: {}  # the scale profile's second simulator: its own copy of the generated world
