# tests/bench/gui.mk - `make bench-gui`: scanfit-gtk's edit -> new frame
# latency in the real window (Xvfb) over scripted drags on the built-in and
# the ICT head -> $(BUILDDIR)/bench/gui.json (goal: p95 <= 16 ms).

BENCHES += gui
GUI_BENCH_DRAGS ?= 200

## bench-gui: edit -> frame latency p50/p95/max in the real window, built-in and ICT head -> $(BUILDDIR)/bench/gui.json
bench-gui: $(BUILDDIR)/scanfit-gtk $(BUILDDIR)/scanfit $(BUILDDIR)/tests/fit_truth
	@mkdir -p $(BUILDDIR)/bench
	$(Q)BUILDDIR=$(abspath $(BUILDDIR)) SHARED_DIR=$(SHARED_DIR) bash tests/bench/gui_bench.sh \
		$(BUILDDIR)/bench/gui.json $(GUI_BENCH_DRAGS)
