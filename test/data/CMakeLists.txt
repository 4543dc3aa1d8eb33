# data/: the shipped column files against what their CSVs held, through both readers.
maghead_add_test(test_column_file LABEL unit SOURCES test_column_file.cpp LIBS maghead_test_support)
maghead_add_test(test_column_file_python LABEL replay SOURCES test_column_file_python.cpp LIBS maghead_test_support)
