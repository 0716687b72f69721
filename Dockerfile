# TVSim on Debian 12: the same packages and build commands as the README.
FROM debian:bookworm-slim AS build
RUN apt-get update && apt-get install -y --no-install-recommends \
        build-essential cmake pkg-config ca-certificates \
        libwebsockets-dev libcjson-dev libsundials-dev libsqlite3-dev libmatio-dev npm \
    && rm -rf /var/lib/apt/lists/*
WORKDIR /src
COPY . .
# Only what the page loads (uPlot); ESLint, a devDependency, is for the test suite.
RUN npm ci --prefix web --omit=dev --no-audit --no-fund
RUN cmake -S . -B build -DCMAKE_BUILD_TYPE=Release -DTVSIM_WERROR=ON \
    && cmake --build build -j"$(nproc)"

FROM debian:bookworm-slim
RUN apt-get update && apt-get install -y --no-install-recommends \
        libwebsockets17 libcjson1 libsundials-cvode6 libsundials-nvecserial6 \
        libsundials-sunlinsol3 libsundials-sunmatrix4 libsqlite3-0 libmatio11 \
    && rm -rf /var/lib/apt/lists/*
COPY --from=build /src/build/server/tvsim /usr/local/bin/tvsim
COPY --from=build /src/scenarios /usr/share/tvsim/scenarios
COPY --from=build /src/web /usr/share/tvsim/web
WORKDIR /usr/share/tvsim
EXPOSE 8080
CMD ["tvsim", "serve", "--host", "0.0.0.0", "--web-dir", "/usr/share/tvsim/web"]
