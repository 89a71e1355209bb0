# The zenfleet image used by deploy/compose.yaml: `docker compose -f deploy/compose.yaml up`.
FROM python:3.11-slim
WORKDIR /app
COPY . /app
RUN pip install --no-cache-dir /app
ENTRYPOINT ["zenfleet"]
