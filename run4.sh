V=/work/main/.venv/bin
$V/python /work/main/tests/ros/plain_subscriber.py /tmp/ff2/s1.json sensor /fin1/root_pitch > /dev/null 2>&1 &
$V/python /work/main/tests/ros/plain_subscriber.py /tmp/ff2/s2.json sensor /fin2/root_pitch > /dev/null 2>&1 &
$V/python /work/main/tests/ros/plain_subscriber.py /tmp/ff2/s3.json sensor /fin3/root_pitch > /dev/null 2>&1 &
$V/python /work/main/tests/ros/plain_subscriber.py /tmp/ff2/s4.json sensor /fin4/root_pitch > /dev/null 2>&1 &
sleep 4
for i in 1 2 3; do $V/sim_node --ros-args -p duration_s:=12.0 -p record_dir:=/tmp/ff2/runs -r __ns:=/fin$i > fin$i.log 2>&1 & done
$V/py-spy record -r 250 --nonblocking -f speedscope -o spy4.json --threads -- $V/sim_node --ros-args -p duration_s:=12.0 -p record_dir:=/tmp/ff2/runs -r __ns:=/fin4 > fin4.log 2>&1
wait %5 %6 %7
pkill -INT -f plain_subscriber.py
