# tests/bench/stitch.mk - bench-stitch: stitching a 4096-row x 8192-column RGB
# scan from recorded slits and a step timeline, against memcpy of the same
# bytes in the same run; writes $(BUILDDIR)/bench/stitch.json. On this
# machine it also runs the arm64 build (NEON kernel) under qemu-aarch64 and
# adds its figures as "arm64_emulated" (emulated: information only, not the
# station's speed); with ARCH=arm64 it runs only that.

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
ifeq ($(ARCH),arm64)
	$(Q)BENCH_EMULATOR=qemu-aarch64 $(TEST_RUNNER) $(BENCH_STITCH) $(BUILDDIR)/bench/stitch.json
else
	$(Q)$(BENCH_STITCH) $(BUILDDIR)/bench/stitch.json
	$(Q)$(MAKE) --no-print-directory ARCH=arm64 BUILDDIR=$(BUILDDIR)/arm64 bench-stitch
	$(Q)jq --slurpfile a $(BUILDDIR)/arm64/bench/stitch.json '. + {arm64_emulated: $$a[0]}' \
		$(BUILDDIR)/bench/stitch.json > $(BUILDDIR)/bench/stitch.json.tmp && \
		mv $(BUILDDIR)/bench/stitch.json.tmp $(BUILDDIR)/bench/stitch.json
endif
