# The MARLAS image: no base image (nothing is pulled). scripts/docker-build.sh stages rootfs/
# next to this file: the three binaries, the shared libraries `ldd` lists for them, the dynamic
# loader and /etc/nsswitch.conf; docker adds /etc/hosts and /etc/resolv.conf at run time.
FROM scratch
COPY rootfs/ /
ENV PATH=/usr/local/bin
WORKDIR /
# No ENTRYPOINT: each compose service names the binary it runs.
CMD ["marlas", "--help"]
