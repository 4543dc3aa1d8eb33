maghead_add_benchmark(xbus SOURCES bench_xbus.cpp LIBS maghead_core)
