maghead_add_benchmark(geomag SOURCES bench_wmm.cpp LIBS maghead_core)
