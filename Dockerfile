# One image for both sides of the paper's split: the workstation and the robot
# run the same distribution with different entry points (docker-compose.yml).
FROM python:3.11-slim AS base
WORKDIR /app
COPY pyproject.toml README.md LICENSE constraints.txt ./
COPY clamr ./clamr
COPY shop ./shop
COPY workstation ./workstation
COPY robot ./robot
COPY warehouse_maps ./warehouse_maps
RUN pip install --no-cache-dir -c constraints.txt .
# Unprivileged at run time: nothing here needs root.
RUN useradd --create-home khepera
USER khepera

# The workstation with the real SHOP2: SBCL and cl-iterate from Debian; the
# SHOP2 sources are mounted from the host (see the `sbcl` profile).
FROM base AS sbcl
USER root
RUN apt-get update \
    && apt-get install -y --no-install-recommends sbcl cl-iterate \
    && rm -rf /var/lib/apt/lists/*
USER khepera
