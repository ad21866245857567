# tests/bench/library.mk - bench-library: scan library imports per second and
# search latency p50/p95 at 10^3, 10^4, 10^5 scans on SQLite and PostgreSQL;
# writes $(BUILDDIR)/bench/library.json. LIBRARY_BENCH_MAX=10000 for a short run.

BENCHES += library
BENCH_LIBRARY := $(BUILDDIR)/bench/bench_library
BENCH_PROGS += $(BENCH_LIBRARY)
LIBRARY_BENCH_MAX ?= 100000

$(BENCH_LIBRARY): $(call obj,tests/bench/bench_library.c) $(ALL_LIBS)
	@mkdir -p $(dir $@)
	$(if $(Q),@echo "  LD      $@")
	$(Q)$(CC) $(LDFLAGS) -o $@ $(link_inputs) $(ALL_LDLIBS)

.PHONY: bench-library
## bench-library: scan library imports/s and search p50/p95 at 10^3..10^5 scans, both backends -> $(BUILDDIR)/bench/library.json
bench-library: $(BENCH_LIBRARY)
	@mkdir -p $(BUILDDIR)/bench
	$(Q)$(BENCH_LIBRARY) $(BUILDDIR)/bench/library.json $(LIBRARY_BENCH_MAX)
