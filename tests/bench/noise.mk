# tests/bench/noise.mk - bench-noise: the cost of the Noise layer on its own
# (issue 11): XX and KK handshakes per second (both sides in one process) and
# encrypted-record seal + open throughput by record size, in CPU time;
# writes $(BUILDDIR)/bench/noise.json. The link does not use it yet, so the
# issue's encrypted-vs-plain download figures are not measured here.

BENCHES += noise
BENCH_NOISE := $(BUILDDIR)/bench/bench_noise

$(BENCH_NOISE): $(call obj,tests/bench/bench_noise.c) $(ALL_LIBS)
	@mkdir -p $(dir $@)
	$(if $(Q),@echo "  LD      $@")
	$(Q)$(CC) $(LDFLAGS) -o $@ $(link_inputs) $(ALL_LDLIBS)

.PHONY: bench-noise
## bench-noise: Noise handshakes/s and record seal+open MB/s -> $(BUILDDIR)/bench/noise.json
bench-noise: $(BENCH_NOISE)
	@mkdir -p $(BUILDDIR)/bench
	$(Q)$(BENCH_NOISE) $(BUILDDIR)/bench/noise.json
