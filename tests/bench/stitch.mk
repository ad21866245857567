# tests/bench/stitch.mk - bench-stitch: stitching a 4096-row x 8192-column RGB
# scan from recorded slits and a step timeline, against memcpy of the same
# bytes in the same run; writes $(BUILDDIR)/bench/stitch.json.

BENCHES += stitch
BENCH_STITCH := $(BUILDDIR)/bench/bench_stitch
BENCH_PROGS += $(BENCH_STITCH)

$(BENCH_STITCH): $(call obj,tests/bench/bench_stitch.c) $(LIBFW) $(LIBCOMMON)
	@mkdir -p $(dir $@)
	$(if $(Q),@echo "  LD      $@")
	$(Q)$(CC) $(LDFLAGS) -o $@ $(link_inputs) $(FW_LIBS) $(COMMON_LIBS) $(LDLIBS)

.PHONY: bench-stitch
## bench-stitch: stitcher throughput vs memcpy -> $(BUILDDIR)/bench/stitch.json
bench-stitch: $(BENCH_STITCH)
	@mkdir -p $(BUILDDIR)/bench
	$(Q)$(BENCH_STITCH) $(BUILDDIR)/bench/stitch.json
