# waits for the protocol workers, then runs the additions with two workers
while pgrep -f "worker.py [12]$" > /dev/null; do sleep 20; done
for w in 3 4; do python3 /work/s14/worker.py $w jobs_additions.txt > /work/s14/logs/worker$w.out 2>&1 & done
wait
