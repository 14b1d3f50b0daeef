# keepout in a container (docs/INSTALL.md): the same steps as
# scripts/fresh-debian.sh, which is how they are tested (this project's
# machines cannot run containers). Docker, Podman, or Apptainer from the image:
#
#   podman build -t keepout -f Containerfile .     # --build-arg RELEASE=trixie for Debian 13
#   podman run --rm keepout                        # make demo: Table 1 at demo scale
#   podman run --rm keepout make test
ARG RELEASE=bookworm
FROM docker.io/library/debian:${RELEASE}
ENV DEBIAN_FRONTEND=noninteractive LANG=C.UTF-8
RUN apt-get update -qq && apt-get install -y -qq --no-install-recommends make git ca-certificates \
    && rm -rf /var/lib/apt/lists/*
COPY . /root/keepout
WORKDIR /root/keepout
# the packages (scripts/setup.sh) and the release build, in the image
RUN make release && rm -rf /var/lib/apt/lists/*
CMD ["make", "demo"]
