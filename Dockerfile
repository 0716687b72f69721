# TVSim on Debian 12: the same packages and build commands as the README.
# docs/deploy.md "In a container" says how to run it (keys, TLS, volume);
# tests/lint/check_dockerfile.py checks this file against the built binary.
FROM debian:bookworm-slim AS build
RUN apt-get update && apt-get install -y --no-install-recommends \
        build-essential cmake pkg-config ca-certificates \
        libwebsockets-dev libcjson-dev libsundials-dev libsqlite3-dev libmatio-dev libpq-dev \
        libssl-dev \
        npm \
    && rm -rf /var/lib/apt/lists/*
WORKDIR /src
COPY . .
# Only what the page loads (uPlot); ESLint, a devDependency, is for the test suite.
RUN npm ci --prefix web --omit=dev --no-audit --no-fund
RUN cmake -S . -B build -DCMAKE_BUILD_TYPE=Release -DTVSIM_WERROR=ON \
    && cmake --build build -j"$(nproc)" --target tvsim

FROM debian:bookworm-slim
# The shared libraries the binaries link (libpq5: the PostgreSQL store; libssl3:
# libcrypto's SHA-256 of API keys), and curl
# for the health check.
RUN apt-get update && apt-get install -y --no-install-recommends \
        libwebsockets17 libcjson1 libsundials-cvode6 libsundials-nvecserial6 \
        libsundials-sunlinsol3 libsundials-sunmatrix4 libsqlite3-0 libmatio11 libpq5 libssl3 \
        curl ca-certificates \
    && rm -rf /var/lib/apt/lists/*
# tvsim runs tvsim-full, beside it, for serve, worker, sweep, keys and MAT-files.
COPY --from=build /src/build/server/tvsim /usr/local/bin/tvsim
COPY --from=build /src/build/server/tvsim-full /usr/local/bin/tvsim-full
COPY --from=build /src/scenarios /usr/share/tvsim/scenarios
COPY --from=build /src/web /usr/share/tvsim/web
# An unprivileged user owns the data directory (the SQLite store and its keys);
# nothing else in the image is writable by it.
RUN useradd --system --uid 10001 --home-dir /var/lib/tvsim --shell /usr/sbin/nologin tvsim \
    && mkdir -p /var/lib/tvsim && chown tvsim:tvsim /var/lib/tvsim
VOLUME ["/var/lib/tvsim"]
# Every `tvsim serve` option is also an environment variable TVSIM_NAME (docs/security.md):
# e.g. -e TVSIM_TLS_CERT=/run/secrets/cert.pem -e TVSIM_TLS_KEY=/run/secrets/key.pem,
# -e TVSIM_ALLOWED_ORIGINS=https://dash.example, -e TVSIM_STORE=postgresql://...
ENV TVSIM_HOST=0.0.0.0 \
    TVSIM_PORT=8080 \
    TVSIM_DATA_DIR=/var/lib/tvsim \
    TVSIM_WEB_DIR=/usr/share/tvsim/web \
    TVSIM_SCENARIOS_DIR=/usr/share/tvsim/scenarios
USER tvsim
WORKDIR /var/lib/tvsim
EXPOSE 8080
# Over TLS the check speaks https (-k: the certificate names the public host).
HEALTHCHECK --interval=30s --timeout=5s --start-period=10s --retries=3 \
    CMD curl -fsS -k "$( [ -n "$TVSIM_TLS_CERT" ] && echo https || echo http )://127.0.0.1:${TVSIM_PORT}/api/v1/health" >/dev/null || exit 1
CMD ["tvsim", "serve"]
