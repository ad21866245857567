# tests/bench/texmap.mk - texture-coordinate update speed on the ICT head and a
# ~1M-vertex subdivision, against scipy (Debian's /usr/bin/python3 with
# python3-scipy; the bench fails if it is missing) on the same work. A pixel
# difference from scipy that no cocircular tie explains fails the run.

BENCHES += texmap
BENCH_PROGS += $(BUILDDIR)/bench/bench_texmap

$(BUILDDIR)/bench/bench_texmap: $(OBJDIR)/tests/bench/bench_texmap.o $(ALL_LIBS)
	@mkdir -p $(dir $@)
	$(if $(Q),@echo "  LD      $@")
	$(Q)$(CC) $(LDFLAGS) -o $@ $(link_inputs) $(ALL_LDLIBS)

## bench-texmap: texture mapping full/incremental/template timings -> $(BUILDDIR)/bench/texmap.json
bench-texmap: $(BUILDDIR)/bench/bench_texmap
	@mkdir -p $(BUILDDIR)/bench
	$(Q)SHARED_DIR=$(SHARED_DIR) $(BUILDDIR)/bench/bench_texmap \
		$(BUILDDIR)/bench/texmap.json tests/bench/texmap_scipy.py
