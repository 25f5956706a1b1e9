DROP TABLE keqa.memory_segments;
